<mujoco>
    <mesh file="LINK_20_0.obj"/>
    <mesh file="LINK_20_0_hull.obj"/>
    <mesh file="LINK_20_1.obj"/>
    <mesh file="LINK_20_1_hull.obj"/>
</mujoco>
