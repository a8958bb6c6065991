<mujoco>
    <mesh file="EE_FINGER_0.obj"/>
    <mesh file="EE_FINGER_0_hull.obj"/>
    <mesh file="EE_FINGER_1.obj"/>
    <mesh file="EE_FINGER_1_hull.obj"/>
</mujoco>
