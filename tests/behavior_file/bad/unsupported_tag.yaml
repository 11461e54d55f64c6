name: unsupported_tag
duration: !!python/object/apply:os.system ["echo hi"]
behaviors:
  - {name: rest, type: posture, priority: 0}
