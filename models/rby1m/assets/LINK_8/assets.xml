<mujoco>
    <mesh file="LINK_8.obj"/>
    <mesh file="LINK_8_collision_0.obj"/>
    <mesh file="LINK_8_collision_1.obj"/>
    <mesh file="LINK_8_collision_2.obj"/>
    <mesh file="LINK_8_collision_3.obj"/>
    <mesh file="LINK_8_collision_4.obj"/>
    <mesh file="LINK_8_collision_5.obj"/>
    <mesh file="LINK_8_collision_6.obj"/>
    <mesh file="LINK_8_collision_7.obj"/>
    <mesh file="LINK_8_collision_8.obj"/>
    <mesh file="LINK_8_collision_9.obj"/>
    <mesh file="LINK_8_collision_10.obj"/>
    <mesh file="LINK_8_collision_11.obj"/>
    <mesh file="LINK_8_collision_12.obj"/>
    <mesh file="LINK_8_collision_13.obj"/>
</mujoco>
