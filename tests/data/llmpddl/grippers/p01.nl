You control 2 robots, each robot has a left gripper and a right gripper. 
There are 2 rooms and 2 balls. 
robot1 is in room1. robot2 is in room1. 
ball2 is in room1. ball1 is in room1. 
The robots' grippers are free. 
Your goal is to transport the balls to their destinations. 
ball1 should be in room1. 
ball2 should be in room1. 
