<mujoco>
    <mesh file="LINK_16_0.obj"/>
    <mesh file="LINK_16_1.obj"/>
    <mesh file="LINK_16_collision_0.obj"/>
    <mesh file="LINK_16_collision_1.obj"/>
    <mesh file="LINK_16_collision_2.obj"/>
    <mesh file="LINK_16_collision_3.obj"/>
    <mesh file="LINK_16_collision_4.obj"/>
    <mesh file="LINK_16_collision_5.obj"/>
    <mesh file="LINK_16_collision_6.obj"/>
    <mesh file="LINK_16_collision_7.obj"/>
    <mesh file="LINK_16_collision_8.obj"/>
    <mesh file="LINK_16_collision_9.obj"/>
    <mesh file="LINK_16_collision_10.obj"/>
    <mesh file="LINK_16_collision_11.obj"/>
</mujoco>
