<?xml version="1.0"?>
<!-- geoskel default body: an average adult of 1.75 m (Drillis-Contini proportions).
     Frame at the zero pose (a T-pose facing the camera): x = the person's left, y = down,
     z = away from the camera. Links named like the 16 joints of FORMATS.md; the root
     (pelvis) is floating. 25 revolute joints + 6 root DoF = 31 DoF. -->
<robot name="geoskel_body">
  <link name="world"/>
  <link name="head"/>
  <link name="left_elbow"/>
  <link name="left_foot"/>
  <link name="left_hand"/>
  <link name="left_hip"/>
  <link name="left_hip_joint_link_x"/>
  <link name="left_hip_joint_link_y"/>
  <link name="left_knee"/>
  <link name="left_shoulder"/>
  <link name="left_shoulder_joint_link_x"/>
  <link name="left_shoulder_joint_link_y"/>
  <link name="lower_back_link_x"/>
  <link name="lower_back_link_y"/>
  <link name="neck"/>
  <link name="neck_link_x"/>
  <link name="neck_link_y"/>
  <link name="pelvis"/>
  <link name="right_elbow"/>
  <link name="right_foot"/>
  <link name="right_hand"/>
  <link name="right_hip"/>
  <link name="right_hip_joint_link_x"/>
  <link name="right_hip_joint_link_y"/>
  <link name="right_knee"/>
  <link name="right_shoulder"/>
  <link name="right_shoulder_joint_link_x"/>
  <link name="right_shoulder_joint_link_y"/>
  <link name="spine"/>
  <link name="upper_back_link_x"/>
  <link name="upper_back_link_y"/>
  <joint name="root" type="floating">
    <parent link="world"/>
    <child link="pelvis"/>
  </joint>
  <joint name="lower_back_x" type="revolute">
    <parent link="pelvis"/>
    <child link="lower_back_link_x"/>
    <origin xyz="0.0000 -0.2520 0.0000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5236" upper="1.0472" effort="100" velocity="10"/>
  </joint>
  <joint name="lower_back_y" type="revolute">
    <parent link="lower_back_link_x"/>
    <child link="lower_back_link_y"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6981" upper="0.6981" effort="100" velocity="10"/>
  </joint>
  <joint name="lower_back_z" type="revolute">
    <parent link="lower_back_link_y"/>
    <child link="spine"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5236" upper="0.5236" effort="100" velocity="10"/>
  </joint>
  <joint name="upper_back_x" type="revolute">
    <parent link="spine"/>
    <child link="upper_back_link_x"/>
    <origin xyz="0.0000 -0.2520 0.0000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5236" upper="0.7854" effort="100" velocity="10"/>
  </joint>
  <joint name="upper_back_y" type="revolute">
    <parent link="upper_back_link_x"/>
    <child link="upper_back_link_y"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6981" upper="0.6981" effort="100" velocity="10"/>
  </joint>
  <joint name="upper_back_z" type="revolute">
    <parent link="upper_back_link_y"/>
    <child link="neck"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5236" upper="0.5236" effort="100" velocity="10"/>
  </joint>
  <joint name="neck_x" type="revolute">
    <parent link="neck"/>
    <child link="neck_link_x"/>
    <origin xyz="0.0000 -0.2048 -0.0175" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.7854" upper="1.0472" effort="100" velocity="10"/>
  </joint>
  <joint name="neck_y" type="revolute">
    <parent link="neck_link_x"/>
    <child link="neck_link_y"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2217" upper="1.2217" effort="100" velocity="10"/>
  </joint>
  <joint name="neck_z" type="revolute">
    <parent link="neck_link_y"/>
    <child link="head"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6981" upper="0.6981" effort="100" velocity="10"/>
  </joint>
  <joint name="left_shoulder_joint_x" type="revolute">
    <parent link="neck"/>
    <child link="left_shoulder_joint_link_x"/>
    <origin xyz="0.1837 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.7453" upper="1.7453" effort="100" velocity="10"/>
  </joint>
  <joint name="left_shoulder_joint_y" type="revolute">
    <parent link="left_shoulder_joint_link_x"/>
    <child link="left_shoulder_joint_link_y"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.7453" upper="1.7453" effort="100" velocity="10"/>
  </joint>
  <joint name="left_shoulder_joint_z" type="revolute">
    <parent link="left_shoulder_joint_link_y"/>
    <child link="left_shoulder"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7453" upper="1.7453" effort="100" velocity="10"/>
  </joint>
  <joint name="left_elbow_joint" type="revolute">
    <parent link="left_shoulder"/>
    <child link="left_elbow"/>
    <origin xyz="0.3255 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0000" upper="2.6180" effort="100" velocity="10"/>
  </joint>
  <joint name="left_hand_fixed" type="fixed">
    <parent link="left_elbow"/>
    <child link="left_hand"/>
    <origin xyz="0.3311 0.0000 0.0000" rpy="0 0 0"/>
  </joint>
  <joint name="left_hip_joint_x" type="revolute">
    <parent link="pelvis"/>
    <child link="left_hip_joint_link_x"/>
    <origin xyz="0.0963 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.0944" upper="0.6981" effort="100" velocity="10"/>
  </joint>
  <joint name="left_hip_joint_y" type="revolute">
    <parent link="left_hip_joint_link_x"/>
    <child link="left_hip_joint_link_y"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0472" upper="1.0472" effort="100" velocity="10"/>
  </joint>
  <joint name="left_hip_joint_z" type="revolute">
    <parent link="left_hip_joint_link_y"/>
    <child link="left_hip"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8727" upper="1.2217" effort="100" velocity="10"/>
  </joint>
  <joint name="left_knee_joint" type="revolute">
    <parent link="left_hip"/>
    <child link="left_knee"/>
    <origin xyz="0.0000 0.4287 0.0000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.0873" upper="2.6180" effort="100" velocity="10"/>
  </joint>
  <joint name="left_foot_fixed" type="fixed">
    <parent link="left_knee"/>
    <child link="left_foot"/>
    <origin xyz="0.0000 0.4305 0.0000" rpy="0 0 0"/>
  </joint>
  <joint name="right_shoulder_joint_x" type="revolute">
    <parent link="neck"/>
    <child link="right_shoulder_joint_link_x"/>
    <origin xyz="-0.1837 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.7453" upper="1.7453" effort="100" velocity="10"/>
  </joint>
  <joint name="right_shoulder_joint_y" type="revolute">
    <parent link="right_shoulder_joint_link_x"/>
    <child link="right_shoulder_joint_link_y"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.7453" upper="1.7453" effort="100" velocity="10"/>
  </joint>
  <joint name="right_shoulder_joint_z" type="revolute">
    <parent link="right_shoulder_joint_link_y"/>
    <child link="right_shoulder"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7453" upper="1.7453" effort="100" velocity="10"/>
  </joint>
  <joint name="right_elbow_joint" type="revolute">
    <parent link="right_shoulder"/>
    <child link="right_elbow"/>
    <origin xyz="-0.3255 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0000" upper="2.6180" effort="100" velocity="10"/>
  </joint>
  <joint name="right_hand_fixed" type="fixed">
    <parent link="right_elbow"/>
    <child link="right_hand"/>
    <origin xyz="-0.3311 0.0000 0.0000" rpy="0 0 0"/>
  </joint>
  <joint name="right_hip_joint_x" type="revolute">
    <parent link="pelvis"/>
    <child link="right_hip_joint_link_x"/>
    <origin xyz="-0.0963 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.0944" upper="0.6981" effort="100" velocity="10"/>
  </joint>
  <joint name="right_hip_joint_y" type="revolute">
    <parent link="right_hip_joint_link_x"/>
    <child link="right_hip_joint_link_y"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0472" upper="1.0472" effort="100" velocity="10"/>
  </joint>
  <joint name="right_hip_joint_z" type="revolute">
    <parent link="right_hip_joint_link_y"/>
    <child link="right_hip"/>
    <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8727" upper="1.2217" effort="100" velocity="10"/>
  </joint>
  <joint name="right_knee_joint" type="revolute">
    <parent link="right_hip"/>
    <child link="right_knee"/>
    <origin xyz="0.0000 0.4287 0.0000" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.0873" upper="2.6180" effort="100" velocity="10"/>
  </joint>
  <joint name="right_foot_fixed" type="fixed">
    <parent link="right_knee"/>
    <child link="right_foot"/>
    <origin xyz="0.0000 0.4305 0.0000" rpy="0 0 0"/>
  </joint>
</robot>
