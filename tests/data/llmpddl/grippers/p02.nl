You control 2 robots, each robot has a left gripper and a right gripper. 
There are 3 rooms and 4 balls. 
robot2 is in room3. robot1 is in room2. 
ball1 is in room3. ball2 is in room1. ball4 is in room3. ball3 is in room1. 
The robots' grippers are free. 
Your goal is to transport the balls to their destinations. 
ball1 should be in room2. 
ball2 should be in room2. 
ball3 should be in room3. 
ball4 should be in room3. 
