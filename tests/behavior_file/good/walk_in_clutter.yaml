# yaml-language-server: $schema=../../../schema/behavior.schema.json
# A floating-base humanoid standing among obstacles while being pushed: obstacles, contacts,
# pushes, posture targets in every form, joint limits, obstacle avoidance and pose targets.
name: stand_in_clutter
robot: humanoid
base: floating
duration: 10
rate: 500
controller: non_dynamically_consistent
initial:
  base_position: [0, 0, 1.05]
  base_orientation: [2, 0, 0, 0]
contacts: [left_foot, right_foot]
obstacles:
  - name: ball
    shape: sphere
    position: [0.4, 0.0, 1.2]
    size: [0.1]
  - name: table
    shape: box
    position: [0.6, 0.0, 0.4]
    size: [0.3, 0.5, 0.4]
    orientation: [1, 0, 0, 0.1]
    rgba: [0.5, 0.4, 0.3, 1.0]
  - name: pole
    shape: capsule
    position: [0.0, 0.6, 1.0]
    size: [0.05, 1.0]
pushes:
  - body: torso
    force: [30, 0, 0]
    start: 2.0
    duration: 0.2
  - body: pelvis
    force: [0, -20, 0]
    start: 5
    duration: 0.1
    point: [0, 0.05, 0]
behaviors:
  - name: stay_clear
    type: obstacle
    priority: 0
    bodies: [left_hand, right_hand, torso]
    obstacles: [ball, table, pole]
    threshold: 0.08
  - name: limits
    type: joint_limits
    priority: 0
    margin: 0.2
  - name: arm_limits
    type: joint_limits
    priority: 0
    joints: [left_shoulder1, left_elbow]
  - name: torso_pose_sway
    type: pose
    priority: 1
    frame: torso
    point: [0, 0, 0.1]
    target:
      sine:
        amplitude: [0.02, 0.0, 0.0, 0.0, 0.0, 0.1]
        frequency: 0.5
        phase: [0, 0, 0, 0, 0, 1.5707963]
  - name: torso_pose_offset
    type: pose
    priority: 1
    frame: torso
    target: {offset: [0, 0, -0.05, 0, 0, 0]}
  - name: torso_pose_path
    type: pose
    priority: 2
    frame: torso
    target:
      waypoints:
        - {time: 1, value: [0, 0, 1.0, 0, 0, 0]}
  - name: com_over_feet
    type: com
    priority: 1
    target: {value: [0.0, 0.0, 0.9]}
  - name: com_shift
    type: com
    priority: 2
    target:
      offset: [0.0, 0.02, 0.0]
  - name: com_sway
    type: com
    priority: 3
    axes: y
    target:
      sine: {amplitude: [0.03], frequency: 0.2}
  - name: com_path
    type: com
    priority: 3
    axes: x
    target:
      waypoints:
        - {time: 0.5, value: [0.01]}
        - {time: 1.5, value: [0.02]}
  - name: arms_keyframe
    type: posture
    priority: 4
    target: {keyframe: stand}
  - name: arms_value
    type: posture
    priority: 4
    joints: [left_elbow, right_elbow]
    target: {value: [-0.5, -0.5]}
  - name: arms_named_value
    type: posture
    priority: 5
    joints: [left_elbow, right_elbow]
    target:
      value: {left_elbow: -0.4}
  - name: arms_offset
    type: posture
    priority: 5
    target:
      offset: {left_elbow: 0.1, right_elbow: 0.1}
  - name: arms_swing
    type: posture
    priority: 6
    joints: [left_shoulder1, right_shoulder1]
    target:
      sine: {amplitude: [0.3, 0.3], frequency: 1.0, phase: [0.0, 3.14159]}
      offset: [0.0, 0.0]
  - name: knees_path
    type: posture
    priority: 6
    joints: [left_knee, right_knee]
    target:
      waypoints:
        - {time: 1.0, value: [0.2, 0.2]}
        - {time: 3.0, value: {left_knee: 0.4, right_knee: 0.4}}
      relative: true
  - name: effort
    type: effort
    priority: 7
    weight: 0.001
