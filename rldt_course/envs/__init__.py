"""The course's Gymnasium environments (registered by ``import rldt_course``)."""
