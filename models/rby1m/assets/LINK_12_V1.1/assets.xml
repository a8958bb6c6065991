<mujoco>
    <mesh file="LINK_12_0.obj"/>
    <mesh file="LINK_12_0_hull.obj"/>
    <mesh file="LINK_12_1.obj"/>
    <mesh file="LINK_12_1_hull.obj"/>
</mujoco>
