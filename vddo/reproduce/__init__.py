"""Paper reproductions: ``zda_letter`` (Masuya) and ``garofalo`` (semidefinite Lyapunov)."""
