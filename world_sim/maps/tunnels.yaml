# relink built-in map: a tunnel network, 90 m x 75 m, in the spirit of the DARPA SubT courses:
# irregular passages 3-4 m wide through rock, gates instead of doors.
#
# An entrance cavern at the west (x 1-10, y 33-39) holds the base (4, 36); a cavern at the east
# (x 75-88, y 25-40) holds the goal (82.5, 34). Three ways join them: the main drift east, a
# bend north, the upper drift and a drop into the cavern (about 90 m, three turns); a south
# crosscut, by a shaft down from the main drift and a riser up to the east drift; and a north
# drift, by a shaft up from the main drift and a descent into the cavern. A dead-end gallery off
# the bend and a chamber north of the entrance are the places a robot is sent to in vain. Gates
# (1 m thick) close a passage across its width: on the prior map the main way's are open and
# each other way has two closed, so a closed gate on the main way sends the chain round a way
# whose gates may have opened, or leaves none. The rock is written as rectangles, row by row.
name: tunnels
size: [90, 75]
resolution: 0.5
origin: [0, 0]
base: [4.0, 36.0]
goal: [82.5, 34.0]
walls:  # the rock, row by row
  - [0, 0, 90, 12]
  - [0, 12, 19, 21]
  - [66, 12, 24, 13.5]
  - [22, 15, 40, 13.5]
  - [88.5, 25.5, 1.5, 15]
  - [22, 28.5, 53, 4.5]
  - [0, 33, 1, 6]
  - [10, 33, 9, 1.5]
  - [22, 33, 27, 1.5]
  - [62, 33, 13, 3]
  - [49, 36, 26, 4.5]
  - [10, 37.5, 12, 1.5]
  - [25, 37.5, 20, 12]
  - [0, 39, 9, 7.5]
  - [12, 39, 10, 7.5]
  - [49, 40.5, 28, 5.5]
  - [81, 40.5, 1.5, 9]
  - [85.5, 40.5, 4.5, 24.5]
  - [0, 46.5, 6, 10.5]
  - [18, 46.5, 4, 10.5]
  - [25, 49.5, 57.5, 12]
  - [0, 57, 22, 8]
  - [0, 65, 90, 10]
doors:  # gates across the passages
  - {name: g_main, rect: [26, 34.5, 1, 3], open: true}
  - {name: g_upper, rect: [64, 46, 1, 3.5], open: true}
  - {name: g_south_w, rect: [41, 12, 1, 3], open: true}
  - {name: g_south_e, rect: [56, 12, 1, 3], open: true}
  - {name: g_north_w, rect: [52.5, 61.5, 1, 3.5], open: true}
  - {name: g_gallery, rect: [52.5, 33, 1, 3], open: false}
  - {name: g_south_shaft, rect: [19, 22.5, 3, 1], open: false}
  - {name: g_riser, rect: [62, 19.5, 4, 1], open: false}
  - {name: g_east, rect: [71, 25.5, 1, 3], open: true}
  - {name: g_north_shaft, rect: [22, 52.5, 3, 1], open: false}
  - {name: g_north_e, rect: [71, 61.5, 1, 3.5], open: true}
  - {name: g_north_descent, rect: [82.5, 51, 3, 1], open: false}
  - {name: g_chamber, rect: [9, 42, 3, 1], open: false}
