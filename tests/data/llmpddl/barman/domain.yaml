name: barman
