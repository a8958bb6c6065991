<mujoco>
    <mesh file="NECK_2_0.obj"/>
    <mesh file="NECK_2_0_hull.obj"/>
    <mesh file="NECK_2_1.obj"/>
    <mesh file="NECK_2_1_hull.obj"/>
</mujoco>
