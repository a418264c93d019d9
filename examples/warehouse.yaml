# A ROS map_server occupancy grid (image, resolution, origin, negate, occupied_thresh,
# free_thresh) with the keys HJCar adds: the goal pose, named starts and the solver's grid.
image: warehouse.png
resolution: 0.01
origin: [-1.0, -0.75, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
name: warehouse
description: two rooms joined by a doorway; park between the carts in the right room
goals:
  - [0.66, -0.62, 1.5707963267948966]
starts:
  shelves: [-0.5, 0.05, 0.0]
grid_shape: [161, 121, 72]
