"""The PyBullet kitchen: scene, hand, controller, tools, events, outcome, recorder."""
