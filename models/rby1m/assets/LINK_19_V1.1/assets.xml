<mujoco>
    <mesh file="LINK_19_0.obj"/>
    <mesh file="LINK_19_0_hull.obj"/>
    <mesh file="LINK_19_1.obj"/>
    <mesh file="LINK_19_1_hull.obj"/>
</mujoco>
