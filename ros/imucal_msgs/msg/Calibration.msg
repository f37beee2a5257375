# The accepted calibration of one sensor kind of one IMU, as `imucal run --ros` publishes it on
# NS/calibration/accel, NS/calibration/gyro and NS/calibration/mag (RELIABLE, TRANSIENT_LOCAL,
# KEEP_LAST 1: a late-joining subscriber gets each kind's current calibration).
#
# Units are SI (REP 103): accelerometer m/s^2, gyroscope rad/s, magnetometer tesla; temperature
# degC (as sensor_msgs/Temperature). Matrices are row-major 3x3 (element 3*row + col).
#
#   accel, mag:  corrected = matrix * (reading - bias); |corrected| is about radius
#                (9.80665 m/s^2 for 1 g; the local field strength in tesla). gyro_* are 0 / 1.
#   gyro:        true rate = (reading - bias(T)) / gyro_scale, per axis, at die temperature T:
#                bias(T) = gyro_bias + gyro_temp_slope * (T - gyro_temp_ref)
#                (gyro_temp_slope 0 without a temperature model); matrix = identity, bias = 0,
#                radius = 0.
# Standard deviations are 0 where not estimated.

uint8 KIND_ACCEL = 0
uint8 KIND_GYRO = 1
uint8 KIND_MAG = 2

# stamp: sample time of the acceptance (ROS time); frame_id: the sensor's frame (--frame-id).
std_msgs/Header header
string sensor_id                # imucal's sensor_id
uint8 kind                      # KIND_*
uint32 version                  # increases with every accepted change of this sensor and kind

float64[9] matrix               # A [radius unit per reading unit]
float64[3] bias                 # b [m/s^2 | T]
float64 radius                  # [m/s^2 | T]
float64[9] matrix_std
float64[3] bias_std             # [m/s^2 | T]

float64[3] gyro_bias            # at gyro_temp_ref [rad/s]
float64[3] gyro_scale           # [1]
float64[3] gyro_bias_std        # [rad/s]
float64[3] gyro_scale_std       # [1]
float64 gyro_temp_ref           # T0 of the temperature model [degC]
float64[3] gyro_temp_slope      # [rad/s per degC]
float64[3] gyro_temp_slope_std  # [rad/s per degC]

float64 coverage                # fraction of directions seen [0, 1]
float64 residual                # estimated noise level [m/s^2 | rad/s | T]
float64 samples                 # effective number of samples used
