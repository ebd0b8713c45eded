# The floor a camera saw in one frame: where its image corners' rays meet the plane of the
# robots' tops, in order round the quadrilateral.
float64[4] x  # [m] arena frame
float64[4] y  # [m] arena frame
