; written in upper case, as some generators do: PDDL names are case-insensitive
(DEFINE (PROBLEM LOGISTICS-2-3)
  (:DOMAIN LOGISTICS)
  (:OBJECTS APN1 - AIRPLANE
            APT1 APT2 - AIRPORT
            POS1 POS2 - LOCATION
            CIT1 CIT2 - CITY
            TRU1 TRU2 - TRUCK
            OBJ21 - PACKAGE)
  (:INIT (AT APN1 APT2)
         (AT TRU1 APT1) (AT TRU2 POS2)
         (AT OBJ21 POS2)
         (IN-CITY POS1 CIT1) (IN-CITY APT1 CIT1)
         (IN-CITY POS2 CIT2) (IN-CITY APT2 CIT2))
  (:GOAL (AND (AT OBJ21 POS1))))
