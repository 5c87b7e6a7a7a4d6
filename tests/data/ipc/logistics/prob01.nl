Package obj11 waits at pos1 in city cit1; truck tru1 is there too. Bring obj11 to the airport apt1 of cit1.
