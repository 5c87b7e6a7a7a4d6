(define (problem blocksworld-n3-p02)
  (:domain blocksworld)
  (:objects
    b1 b2 b3 - block
  )
  (:init
    (arm-empty)
    (on-table b2)
    (on b3 b2)
    (on b1 b3)
    (clear b1)
  )
  (:goal (and
    (on-table b2)
    (on b1 b2)
    (on b3 b1)
  ))
)
