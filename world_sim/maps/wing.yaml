# relink built-in map: a hospital wing, 120 m x 60 m: one long corridor and few detours.
#
# One east-west corridor (y 26-30) runs the whole width, with fire doors across it at x 30 and
# x 90. Six rooms south of it (y 1-25, 19-20 m wide) open onto it and onto each other by doors
# that alternate open and closed. North of it, a spine corridor (x 58-62) leads up between a
# block of three rooms to the west and three to the east; the goal (92, 45) is in the middle
# room of the east block, NE2. Walls are 1 m thick. The base (3, 28) stands at the west end of
# the corridor. On the prior map the chain runs straight along the corridor and turns into
# NE2 (about 105 m): closing the east fire door or NE2's door sends it round through rooms, by
# doors that may be closed, and the spine is the only other way north.
#
# Room (free area, metres)        doors
#   S1..S6  y 1-25, x 1-20 | 21-40 | 41-60 | 61-80 | 81-100 | 101-119
#           d_s1..d_s6 to the corridor; d_s1_s2 .. d_s5_s6 between them
#   NW1 x 1-20, NW2 x 21-39, NW3 x 40-57, y 31-59: d_nw1..d_nw3, d_nw1_nw2, d_nw2_nw3, d_nw3_spine
#   NE1 x 63-82, NE2 x 83-101, NE3 x 102-119, y 31-59: d_ne1..d_ne3, d_ne1_ne2, d_ne2_ne3,
#           d_ne1_spine; the goal in NE2
name: wing
size: [120, 60]
resolution: 0.5
origin: [0, 0]
base: [3, 28]
goal: [92, 45]
walls:
  # outer walls
  - [0, 0, 120, 1]
  - [0, 59, 120, 1]
  - [0, 0, 1, 60]
  - [119, 0, 1, 60]
  # the corridor (y 26-30), open to the spine at x 58-62
  - [0, 25, 120, 1]
  - [0, 30, 58, 1]
  - [62, 30, 58, 1]
  # the spine (x 58-62)
  - [57, 31, 1, 28]
  - [62, 31, 1, 28]
  # south rooms
  - [20, 1, 1, 24]
  - [40, 1, 1, 24]
  - [60, 1, 1, 24]
  - [80, 1, 1, 24]
  - [100, 1, 1, 24]
  # north rooms, west block and east block
  - [20, 31, 1, 28]
  - [39, 31, 1, 28]
  - [82, 31, 1, 28]
  - [101, 31, 1, 28]
doors:
  # fire doors
  - {name: f_west, rect: [30, 26, 1, 4], open: true}
  - {name: f_east, rect: [90, 26, 1, 4], open: true}
  - {name: f_spine, rect: [58, 40, 4, 1], open: true}
  # south rooms
  - {name: d_s1, rect: [8, 25, 3, 1], open: true}
  - {name: d_s2, rect: [32, 25, 3, 1], open: false}
  - {name: d_s3, rect: [48, 25, 3, 1], open: true}
  - {name: d_s4, rect: [70, 25, 3, 1], open: false}
  - {name: d_s5, rect: [86, 25, 3, 1], open: true}
  - {name: d_s6, rect: [110, 25, 3, 1], open: false}
  - {name: d_s1_s2, rect: [20, 10, 1, 3], open: false}
  - {name: d_s2_s3, rect: [40, 10, 1, 3], open: true}
  - {name: d_s3_s4, rect: [60, 10, 1, 3], open: false}
  - {name: d_s4_s5, rect: [80, 10, 1, 3], open: true}
  - {name: d_s5_s6, rect: [100, 10, 1, 3], open: false}
  # north rooms
  - {name: d_nw1, rect: [8, 30, 3, 1], open: true}
  - {name: d_nw2, rect: [24, 30, 3, 1], open: false}
  - {name: d_nw3, rect: [46, 30, 3, 1], open: true}
  - {name: d_nw1_nw2, rect: [20, 45, 1, 3], open: false}
  - {name: d_nw2_nw3, rect: [39, 45, 1, 3], open: true}
  - {name: d_nw3_spine, rect: [57, 50, 1, 3], open: true}
  - {name: d_ne1, rect: [70, 30, 3, 1], open: true}
  - {name: d_ne2, rect: [93, 30, 3, 1], open: true}
  - {name: d_ne3, rect: [110, 30, 3, 1], open: false}
  - {name: d_ne1_ne2, rect: [82, 45, 1, 3], open: false}
  - {name: d_ne2_ne3, rect: [101, 45, 1, 3], open: true}
  - {name: d_ne1_spine, rect: [62, 50, 1, 3], open: true}
