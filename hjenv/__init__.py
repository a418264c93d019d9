"""HJCar Gymnasium environments."""
