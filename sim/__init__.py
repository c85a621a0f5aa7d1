"""MuJoCo simulation: randomized switch/cable scenes, segmentation rendering, sim backend."""
