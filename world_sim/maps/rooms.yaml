# relink built-in map: a block of many small rooms, 81 m x 81 m, and no corridor.
#
# 8 x 8 rooms of 9 m x 9 m (room (I, J): x 10I+1 to 10I+10, y 10J+1 to 10J+10), 1 m walls. A door
# (2 m) in the middle of a wall joins two rooms; every door of a row or a column is on one line,
# so a line of open doors is a long sight line, and a closed one cuts it. Rows 0, 3 and 7 and
# columns 0, 4 and 7 have a door in every wall, the rest one wall in about three. The doors of
# the outer rows and columns start open (the prior map's two ways, round either side), of the
# others about two in three. The base (5.5, 5.5) is in room (0, 0), the goal (75.5, 75.5) in room (7, 7).
# A chain runs along lines of open doors and turns in a room where two lines cross: it needs a
# robot at each turn, so the way with fewest turns beats the shortest.
name: rooms
size: [81, 81]
resolution: 0.5
origin: [0, 0]
base: [5.5, 5.5]
goal: [75.5, 75.5]
walls:  # the walls between rooms, rows then columns
  - [0, 0, 81, 1]
  - [0, 10, 81, 1]
  - [0, 20, 81, 1]
  - [0, 30, 81, 1]
  - [0, 40, 81, 1]
  - [0, 50, 81, 1]
  - [0, 60, 81, 1]
  - [0, 70, 81, 1]
  - [0, 80, 81, 1]
  - [0, 0, 1, 81]
  - [10, 0, 1, 81]
  - [20, 0, 1, 81]
  - [30, 0, 1, 81]
  - [40, 0, 1, 81]
  - [50, 0, 1, 81]
  - [60, 0, 1, 81]
  - [70, 0, 1, 81]
  - [80, 0, 1, 81]
doors:  # e_IJ: the east door of room (I, J); n_IJ: its north door
  - {name: e_00, rect: [10, 4.5, 1, 2], open: true}
  - {name: n_00, rect: [4.5, 10, 2, 1], open: true}
  - {name: n_01, rect: [4.5, 20, 2, 1], open: true}
  - {name: n_02, rect: [4.5, 30, 2, 1], open: true}
  - {name: e_03, rect: [10, 34.5, 1, 2], open: false}
  - {name: n_03, rect: [4.5, 40, 2, 1], open: true}
  - {name: n_04, rect: [4.5, 50, 2, 1], open: true}
  - {name: n_05, rect: [4.5, 60, 2, 1], open: true}
  - {name: e_06, rect: [10, 64.5, 1, 2], open: false}
  - {name: n_06, rect: [4.5, 70, 2, 1], open: true}
  - {name: e_07, rect: [10, 74.5, 1, 2], open: true}
  - {name: e_10, rect: [20, 4.5, 1, 2], open: true}
  - {name: n_11, rect: [14.5, 20, 2, 1], open: true}
  - {name: e_12, rect: [20, 24.5, 1, 2], open: true}
  - {name: e_13, rect: [20, 34.5, 1, 2], open: true}
  - {name: e_15, rect: [20, 54.5, 1, 2], open: true}
  - {name: n_15, rect: [14.5, 60, 2, 1], open: true}
  - {name: e_17, rect: [20, 74.5, 1, 2], open: true}
  - {name: e_20, rect: [30, 4.5, 1, 2], open: true}
  - {name: e_21, rect: [30, 14.5, 1, 2], open: true}
  - {name: e_23, rect: [30, 34.5, 1, 2], open: true}
  - {name: e_24, rect: [30, 44.5, 1, 2], open: true}
  - {name: e_27, rect: [30, 74.5, 1, 2], open: true}
  - {name: e_30, rect: [40, 4.5, 1, 2], open: true}
  - {name: e_33, rect: [40, 34.5, 1, 2], open: false}
  - {name: n_33, rect: [34.5, 40, 2, 1], open: true}
  - {name: e_36, rect: [40, 64.5, 1, 2], open: false}
  - {name: e_37, rect: [40, 74.5, 1, 2], open: true}
  - {name: e_40, rect: [50, 4.5, 1, 2], open: true}
  - {name: n_40, rect: [44.5, 10, 2, 1], open: true}
  - {name: n_41, rect: [44.5, 20, 2, 1], open: true}
  - {name: e_42, rect: [50, 24.5, 1, 2], open: true}
  - {name: n_42, rect: [44.5, 30, 2, 1], open: true}
  - {name: e_43, rect: [50, 34.5, 1, 2], open: true}
  - {name: n_43, rect: [44.5, 40, 2, 1], open: true}
  - {name: n_44, rect: [44.5, 50, 2, 1], open: true}
  - {name: e_45, rect: [50, 54.5, 1, 2], open: true}
  - {name: n_45, rect: [44.5, 60, 2, 1], open: true}
  - {name: n_46, rect: [44.5, 70, 2, 1], open: true}
  - {name: e_47, rect: [50, 74.5, 1, 2], open: true}
  - {name: e_50, rect: [60, 4.5, 1, 2], open: true}
  - {name: e_51, rect: [60, 14.5, 1, 2], open: true}
  - {name: n_51, rect: [54.5, 20, 2, 1], open: false}
  - {name: e_53, rect: [60, 34.5, 1, 2], open: true}
  - {name: e_54, rect: [60, 44.5, 1, 2], open: true}
  - {name: n_55, rect: [54.5, 60, 2, 1], open: false}
  - {name: e_57, rect: [60, 74.5, 1, 2], open: true}
  - {name: e_60, rect: [70, 4.5, 1, 2], open: true}
  - {name: e_63, rect: [70, 34.5, 1, 2], open: false}
  - {name: e_66, rect: [70, 64.5, 1, 2], open: false}
  - {name: e_67, rect: [70, 74.5, 1, 2], open: true}
  - {name: n_70, rect: [74.5, 10, 2, 1], open: true}
  - {name: n_71, rect: [74.5, 20, 2, 1], open: true}
  - {name: n_72, rect: [74.5, 30, 2, 1], open: true}
  - {name: n_73, rect: [74.5, 40, 2, 1], open: true}
  - {name: n_74, rect: [74.5, 50, 2, 1], open: true}
  - {name: n_75, rect: [74.5, 60, 2, 1], open: true}
  - {name: n_76, rect: [74.5, 70, 2, 1], open: true}
