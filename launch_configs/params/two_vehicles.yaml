# The plants of two_vehicles.yaml. sim.yaml marks its plant `on_exit: shutdown`, so the first
# plant to exit ends the launch (under ros2 launch too): each plant announces its final score
# for 60 s before exiting, time enough for the other game to end as well.
/**:
  ros__parameters:
    linger_s: 60.0
