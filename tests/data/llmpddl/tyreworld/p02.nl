You have a jack, a pump, a wrench, a boot, 9 hubs, 9 nuts, 9 flat tyres, and 9 intact tyres. 
The jack, pump, wrench, and intact tyres are in the boot. 
The boot is unlocked but is closed. 
The intact tyres are not inflated. 
The flat tyres are on the hubs. 
The hubs are on the ground. 
The nuts are tight on the hubs. 
The hubs are fastened. 
Your goal is to replace flat tyres with intact tyres on the hubs. Intact tyres should be inflated. The nuts should be tight on the hubs. The flat tyres, wrench, jack, and pump should be in the boot. The boot should be closed. 
