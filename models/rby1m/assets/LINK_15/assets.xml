<mujoco>
    <mesh file="LINK_15.obj"/>
    <mesh file="LINK_15_collision_0.obj"/>
    <mesh file="LINK_15_collision_1.obj"/>
    <mesh file="LINK_15_collision_2.obj"/>
    <mesh file="LINK_15_collision_3.obj"/>
    <mesh file="LINK_15_collision_4.obj"/>
    <mesh file="LINK_15_collision_5.obj"/>
    <mesh file="LINK_15_collision_6.obj"/>
    <mesh file="LINK_15_collision_7.obj"/>
    <mesh file="LINK_15_collision_8.obj"/>
    <mesh file="LINK_15_collision_9.obj"/>
    <mesh file="LINK_15_collision_10.obj"/>
    <mesh file="LINK_15_collision_11.obj"/>
    <mesh file="LINK_15_collision_12.obj"/>
</mujoco>
