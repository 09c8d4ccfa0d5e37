# The interface package is nested inside the root package, where colcon does not
# look by itself; each verb needs both base paths.
build:
  base-paths: [".", "ball_throw_interfaces"]
list:
  base-paths: [".", "ball_throw_interfaces"]
test:
  base-paths: [".", "ball_throw_interfaces"]
