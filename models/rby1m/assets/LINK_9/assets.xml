<mujoco>
    <mesh file="LINK_9_0.obj"/>
    <mesh file="LINK_9_1.obj"/>
    <mesh file="LINK_9_collision_0.obj"/>
    <mesh file="LINK_9_collision_1.obj"/>
    <mesh file="LINK_9_collision_2.obj"/>
    <mesh file="LINK_9_collision_3.obj"/>
    <mesh file="LINK_9_collision_4.obj"/>
    <mesh file="LINK_9_collision_5.obj"/>
    <mesh file="LINK_9_collision_6.obj"/>
    <mesh file="LINK_9_collision_7.obj"/>
    <mesh file="LINK_9_collision_8.obj"/>
</mujoco>
