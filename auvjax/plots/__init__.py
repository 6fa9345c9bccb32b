"""Figures: the paper's (:mod:`.paper`), a Monte Carlo batch's (:mod:`.montecarlo`), a
comparison's (:mod:`.compare`) and the animation (:mod:`.animate`). Each module loads
matplotlib where it draws; import them on demand."""
