name: merge_key
duration: 2
behaviors:
  - <<: {type: posture, priority: 0}
    name: rest
