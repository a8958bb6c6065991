# HoMMI paper, appendix Table "Whole-body IK parameters", column "Laundry".
upright: sum  # torso_1 + torso_2 + torso_3 velocities sum to zero
weights:
  w_p: 10000
  w_o: 10000
  w_nom_torso: 50
  w_nom_arm: 50
  w_curr: 50
  w_base_pos: 50
  w_base_ori: 50
  w_com: 100000
  b_xy: [0.08, 0.08]
