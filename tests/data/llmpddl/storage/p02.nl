You have 2 depot storeareas, 1 container storeareas, 2 hoists, 1 crates, 1 container0, 1 depot48, 1 loadarea. 
Depot storeareas are: depot48-1-1 depot48-1-2 
Container storeareas are: container-0-0 
Here is a map of depot storeareas: 

depot48-1-1 depot48-1-2 

According to the map, adjacent depot storeareas are connected. 
All depot storeareas are in depot48. 
crate0 is on container-0-0. 
All crates and container storeareas are in container0. 
All container storeareas are connected to loadarea. 
depot48-1-1 and loadarea are connected. 
hoist1 is in depot48-1-2
hoist0 is in depot48-1-1
All hoists are available. 
Your goal is to move all crates to depot48.