# yaml-language-server: $schema=../../../schema/behavior.schema.json
# The smallest useful file: everything else takes its default.
name: minimal
duration: 1
behaviors:
  - {name: keep_posture, type: posture, priority: 0}
