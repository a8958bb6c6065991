<mujoco>
    <mesh file="LINK_13_0.obj"/>
    <mesh file="LINK_13_0_hull.obj"/>
    <mesh file="LINK_13_1.obj"/>
    <mesh file="LINK_13_1_hull.obj"/>
</mujoco>
