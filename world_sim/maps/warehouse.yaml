# relink built-in map: a warehouse, 120 m x 80 m: shelving aisles, long sight lines, many
# parallel routes.
#
# Nine racks run north-south (x 40, 48, ..., 104; 1 m thick) from y 12 to y 68, each cut at
# y 38-42 by a cross aisle that a roller shutter (r_40 .. r_104) closes or opens; the aisles
# between them are 7 m wide. The open floor west of the racks (x 1-39) and the aisles round
# their ends join every aisle to every other. Two offices in the south-west corner (x 1-30,
# y 1-20) hold the base (5, 5); a dock strip along the north wall (y 73-79) behind four dock
# doors holds the goal (114, 76). On the prior map the chain leaves the office by its north
# door, crosses the floor and runs east along the north aisle to the last dock door: closing
# that door sends it along the dock strip from another; obstacles in the aisles cut the long
# sight lines that make chains short here.
#
# Room (free area, metres)        doors
#   office 1  x 1-15, y 1-20      d_off1 (north), d_off1_off2
#   office 2  x 16-30, y 1-20     d_off2 (north), d_off1_off2, d_off2_east
#   floor     x 1-119, y 1-72 but the offices; racks in it
#   docks     x 1-119, y 73-79    dock_30, dock_60, dock_90, dock_110 (goal)
name: warehouse
size: [120, 80]
resolution: 0.5
origin: [0, 0]
base: [5, 5]
goal: [114, 76]
walls:
  # outer walls
  - [0, 0, 120, 1]
  - [0, 79, 120, 1]
  - [0, 0, 1, 80]
  - [119, 0, 1, 80]
  # offices
  - [0, 20, 31, 1]
  - [30, 1, 1, 19]
  - [15, 1, 1, 19]
  # the docks' wall
  - [0, 72, 120, 1]
  # racks, each in two halves either side of the cross aisle
  - [40, 12, 1, 26]
  - [40, 42, 1, 26]
  - [48, 12, 1, 26]
  - [48, 42, 1, 26]
  - [56, 12, 1, 26]
  - [56, 42, 1, 26]
  - [64, 12, 1, 26]
  - [64, 42, 1, 26]
  - [72, 12, 1, 26]
  - [72, 42, 1, 26]
  - [80, 12, 1, 26]
  - [80, 42, 1, 26]
  - [88, 12, 1, 26]
  - [88, 42, 1, 26]
  - [96, 12, 1, 26]
  - [96, 42, 1, 26]
  - [104, 12, 1, 26]
  - [104, 42, 1, 26]
doors:
  # offices
  - {name: d_off1, rect: [8, 20, 3, 1], open: true}
  - {name: d_off2, rect: [22, 20, 3, 1], open: true}
  - {name: d_off1_off2, rect: [15, 8, 1, 3], open: false}
  - {name: d_off2_east, rect: [30, 8, 1, 3], open: false}
  # roller shutters across the racks' cross aisle
  - {name: r_40, rect: [40, 38, 1, 4], open: true}
  - {name: r_48, rect: [48, 38, 1, 4], open: false}
  - {name: r_56, rect: [56, 38, 1, 4], open: true}
  - {name: r_64, rect: [64, 38, 1, 4], open: false}
  - {name: r_72, rect: [72, 38, 1, 4], open: true}
  - {name: r_80, rect: [80, 38, 1, 4], open: false}
  - {name: r_88, rect: [88, 38, 1, 4], open: true}
  - {name: r_96, rect: [96, 38, 1, 4], open: false}
  - {name: r_104, rect: [104, 38, 1, 4], open: true}
  # dock doors
  - {name: dock_30, rect: [30, 72, 4, 1], open: true}
  - {name: dock_60, rect: [60, 72, 4, 1], open: false}
  - {name: dock_90, rect: [90, 72, 4, 1], open: false}
  - {name: dock_110, rect: [110, 72, 4, 1], open: true}
