<mujoco>
    <mesh file="NECK_0.obj"/>
    <mesh file="NECK_0_hull.obj"/>
</mujoco>
