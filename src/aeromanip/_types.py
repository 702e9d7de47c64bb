"""Type aliases shared by the compiled core and the configuration: fixed-size tuples.

Vectors are 3-tuples and matrices 3-tuples of rows, so that the compiled code keeps them in
registers; a quaternion is a scalar-first 4-tuple."""

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]
Quat = tuple[float, float, float, float]
