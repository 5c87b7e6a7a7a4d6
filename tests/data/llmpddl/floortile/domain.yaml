name: floortile
