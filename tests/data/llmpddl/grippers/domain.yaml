name: gripper-strips
