# HoMMI paper, appendix Table "Whole-body IK parameters", column "Tablescape".
upright: sum  # torso_1 + torso_2 + torso_3 velocities sum to zero
weights:
  w_p: 10000
  w_o: 10000
  w_nom_torso: 200
  w_nom_arm: 10
  w_curr: 10
  w_base_pos: 5000
  w_base_ori: 5000
  w_com: 100000
  b_xy: [0.08, 0.08]
