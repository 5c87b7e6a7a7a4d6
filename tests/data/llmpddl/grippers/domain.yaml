name: grippers
