"""The Nao penalty kick: the robot interface, its PyBullet implementation, scene, camera and vision."""
