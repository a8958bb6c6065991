# HoMMI paper, appendix Table "Whole-body IK parameters", column "Delivery".
upright: fixed  # torso_1, torso_2, torso_3 each held at zero velocity (payload stability)
weights:
  w_p: 10000
  w_o: 10000
  w_nom_torso: 1000
  w_nom_arm: 1000
  w_curr: 1000
  w_base_pos: 50
  w_base_ori: 50
  w_com: 100000
  b_xy: [0.08, 0.08]
