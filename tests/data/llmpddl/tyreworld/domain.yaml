name: tyreworld
