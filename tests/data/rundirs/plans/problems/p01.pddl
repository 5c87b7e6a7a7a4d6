(define (problem blocksworld-n3-p01)
  (:domain blocksworld)
  (:objects
    b1 b2 b3 - block
  )
  (:init
    (arm-empty)
    (on-table b3)
    (on b1 b3)
    (on b2 b1)
    (clear b2)
  )
  (:goal (and
    (on-table b3)
    (on b2 b3)
    (on b1 b2)
  ))
)
