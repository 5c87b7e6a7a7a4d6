You have 5 rows and 3 columns of unpainted floor tiles. 
tile_0-1 tile_0-2 tile_0-3 
tile_1-1 tile_1-2 tile_1-3 
tile_2-1 tile_2-2 tile_2-3 
tile_3-1 tile_3-2 tile_3-3 
tile_4-1 tile_4-2 tile_4-3 
You have 2 robots. 
Each robot can paint in color white or black. 
robot2 is at tile_4-1. 
robot1 is at tile_3-2. 
Your goal is to paint the grid in the following pattern: 
tile_1-1 is white; tile_1-2 is black; tile_1-3 is white; tile_2-1 is black; tile_2-2 is white; tile_2-3 is black; tile_3-1 is white; tile_3-2 is black; tile_3-3 is white; tile_4-1 is black; tile_4-2 is white; tile_4-3 is black. 
