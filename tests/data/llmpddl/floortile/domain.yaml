name: floor-tile
