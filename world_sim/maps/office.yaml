# relink built-in map: an office floor, 100 m x 100 m, in the spirit of Fig. 1(a) of the paper.
#
# A ring of corridors 4 m wide (south y 21-25, north y 71-75, west x 21-25, east x 76-80) with a
# middle corridor (y 46-50) across it, and 18 rooms around and between them. Walls are 1 m thick.
# The base (5, 5) is in the lobby at the south-west corner; the goal (80, 80) is in room G, whose door
# faces the end of the east corridor. On the prior map the shortest route (about 129 m) runs up the
# west corridor and along the north one; the east route is a few metres longer. Fire doors (f_*, 4 m)
# cross the corridors, so closing one cuts a main route; rooms with two or three doors, and the
# room-to-room doors that start closed, are the detours and shortcuts that closures and openings make.
#
# Room (free area, metres)        doors
#   lobby  x 1-20,  y 1-20       d_lobby, d_lobby_s1
#   S1     x 21-40, y 1-20       d_s1, d_lobby_s1, d_s1_s2
#   S2     x 41-60, y 1-20       d_s2, d_s1_s2, d_s2_s3
#   S3     x 61-80, y 1-20       d_s3, d_s2_s3
#   S4     x 81-99, y 1-20       d_s4
#   W1     x 1-20,  y 26-45      d_w1_s, d_w1, d_w1_w2
#   W2     x 1-20,  y 46-70      d_w1_w2, d_w2
#   C1     x 26-50, y 26-45      d_c1_s, d_c1_w, d_c1_c2
#   C2     x 51-75, y 26-45      d_c1_c2, d_c2_e, d_c2_m
#   C3     x 26-50, y 51-70      d_c3_m, d_c3_w, d_c3_c4
#   C4     x 51-75, y 51-70      d_c3_c4, d_c4_n, d_c4_e
#   E1     x 81-99, y 26-47      d_e1_s, d_e1_e, d_e1_e2
#   E2     x 81-99, y 48-70      d_e1_e2, d_e2_e, d_e2_n
#   NW     x 1-25,  y 76-99      d_nw
#   N1     x 26-45, y 76-99      d_n1, d_n1_n2
#   N2     x 46-65, y 76-99      d_n2, d_n1_n2, d_g_n2
#   G      x 66-85, y 76-99      d_goal, d_g_n2, d_g_n4   (goal)
#   N4     x 86-99, y 76-99      d_n4, d_g_n4
name: office
size: [100, 100]
resolution: 0.5
origin: [0, 0]
base: [5, 5]
goal: [80, 80]
walls:
  # outer walls
  - [0, 0, 100, 1]
  - [0, 99, 100, 1]
  - [0, 0, 1, 100]
  - [99, 0, 1, 100]
  # south corridor (y 21-25)
  - [0, 20, 100, 1]
  - [0, 25, 21, 1]
  - [25, 25, 51, 1]
  - [80, 25, 20, 1]
  # south rooms
  - [20, 1, 1, 19]
  - [40, 1, 1, 19]
  - [60, 1, 1, 19]
  - [80, 1, 1, 19]
  # west corridor (x 21-25)
  - [20, 26, 1, 45]
  - [25, 26, 1, 20]
  - [25, 50, 1, 21]
  # east corridor (x 76-80)
  - [75, 26, 1, 20]
  - [75, 50, 1, 21]
  - [80, 26, 1, 45]
  # middle corridor (y 46-50)
  - [25, 45, 51, 1]
  - [25, 50, 51, 1]
  # central rooms, west rooms, east rooms
  - [50, 26, 1, 19]
  - [50, 51, 1, 20]
  - [0, 45, 21, 1]
  - [80, 47, 20, 1]
  # north corridor (y 71-75)
  - [0, 70, 21, 1]
  - [25, 70, 51, 1]
  - [80, 70, 20, 1]
  - [0, 75, 100, 1]
  # north rooms
  - [25, 76, 1, 23]
  - [45, 76, 1, 23]
  - [65, 76, 1, 23]
  - [85, 76, 1, 23]
doors:
  # south rooms
  - {name: d_lobby, rect: [15, 20, 4, 1], open: true}
  - {name: d_lobby_s1, rect: [20, 6, 1, 3], open: false}
  - {name: d_s1, rect: [30, 20, 3, 1], open: true}
  - {name: d_s1_s2, rect: [40, 8, 1, 3], open: true}
  - {name: d_s2, rect: [50, 20, 3, 1], open: false}
  - {name: d_s2_s3, rect: [60, 8, 1, 3], open: true}
  - {name: d_s3, rect: [70, 20, 3, 1], open: true}
  - {name: d_s4, rect: [88, 20, 3, 1], open: true}
  # west rooms
  - {name: d_w1_s, rect: [8, 25, 3, 1], open: true}
  - {name: d_w1, rect: [20, 33, 1, 3], open: true}
  - {name: d_w1_w2, rect: [8, 45, 3, 1], open: true}
  - {name: d_w2, rect: [20, 58, 1, 3], open: true}
  # central rooms
  - {name: d_c1_s, rect: [35, 25, 3, 1], open: true}
  - {name: d_c1_w, rect: [25, 36, 1, 3], open: true}
  - {name: d_c1_c2, rect: [50, 33, 1, 3], open: false}
  - {name: d_c2_e, rect: [75, 36, 1, 3], open: true}
  - {name: d_c2_m, rect: [60, 45, 3, 1], open: true}
  - {name: d_c3_m, rect: [35, 50, 3, 1], open: true}
  - {name: d_c3_w, rect: [25, 60, 1, 3], open: true}
  - {name: d_c3_c4, rect: [50, 60, 1, 3], open: false}
  - {name: d_c4_n, rect: [60, 70, 3, 1], open: true}
  - {name: d_c4_e, rect: [75, 62, 1, 3], open: false}
  # east rooms
  - {name: d_e1_s, rect: [88, 25, 3, 1], open: true}
  - {name: d_e1_e, rect: [80, 36, 1, 3], open: true}
  - {name: d_e1_e2, rect: [88, 47, 3, 1], open: false}
  - {name: d_e2_e, rect: [80, 58, 1, 3], open: true}
  - {name: d_e2_n, rect: [88, 70, 3, 1], open: true}
  # north rooms
  - {name: d_nw, rect: [10, 75, 3, 1], open: true}
  - {name: d_n1, rect: [34, 75, 3, 1], open: true}
  - {name: d_n1_n2, rect: [45, 85, 1, 3], open: true}
  - {name: d_n2, rect: [54, 75, 3, 1], open: false}
  - {name: d_goal, rect: [76, 75, 4, 1], open: true}
  - {name: d_g_n2, rect: [65, 85, 1, 3], open: false}
  - {name: d_g_n4, rect: [85, 85, 1, 3], open: true}
  - {name: d_n4, rect: [91, 75, 3, 1], open: true}
  # fire doors across the corridors
  - {name: f_s, rect: [45, 21, 1, 4], open: true}
  - {name: f_w, rect: [21, 40, 4, 1], open: true}
  - {name: f_m, rect: [50, 46, 1, 4], open: false}
  - {name: f_e, rect: [76, 40, 4, 1], open: true}
  - {name: f_n, rect: [50, 71, 1, 4], open: true}
