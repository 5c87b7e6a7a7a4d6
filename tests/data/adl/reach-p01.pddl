(define (problem reach-1) (:domain reach)
  (:objects n1 n2 n3 n4 - node)
  (:init (source n1) (open n1) (edge n1 n2) (edge n2 n3) (open n4))
  (:goal (and (reach n3) (not (cut n4)))))
