<mujoco>
    <mesh file="NECK_1.obj"/>
    <mesh file="NECK_1_hull.obj"/>
</mujoco>
