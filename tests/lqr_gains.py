"""LQR gains of the StateFeedback FMU's defaults (fmu/src/models/state_feedback.rs).

The plant is the cart-pendulum linearised about the upright position beta = pi + delta
(MODELS.md section 3, "About the upright position"), with the suggested default parameters. The
continuous algebraic Riccati equation A'P + PA - P B R^-1 B' P + Q = 0 is solved from the stable
invariant subspace of the Hamiltonian matrix H = [[A, -B R^-1 B'], [-Q, -A']]: with the stable
eigenvectors stacked as [X1; X2], P = X2 X1^-1 and K = R^-1 B' P. Run it to print the gains and the
closed-loop poles:

    .venv/bin/python tests/lqr_gains.py
"""
import numpy as np

# Suggested defaults of MODELS.md (cart-pendulum).
M, m, l, D, g = 1.0, 0.1, 0.5, 0.1, 9.81
J_CM = m * (2 * l) ** 2 / 12  # uniform rod of length 2 l

# Weights: x = (z, z_dot, delta, delta_dot) with delta = beta - pi; input f [N].
Q = np.diag([10.0, 1.0, 100.0, 1.0])
R = np.array([[1.0]])


def upright_linearisation(M=M, m=m, J_CM=J_CM, l=l, D=D, g=g):
    """A, B of the cart-pendulum about beta = pi (MODELS.md: a42, a43, b4 change sign)."""
    n0 = (M + m) * J_CM + m * M * l**2
    jp = J_CM + m * l**2
    A = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [0.0, -D * jp / n0, (m * l) ** 2 * g / n0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [0.0, -m * l * D / n0, m * l * g * (M + m) / n0, 0.0],
    ])
    B = np.array([[0.0], [jp / n0], [0.0], [m * l / n0]])
    return A, B


def lqr(A, B, Q, R):
    """K, P of the continuous LQR problem via the Hamiltonian's stable eigenvectors."""
    n = A.shape[0]
    Rinv = np.linalg.inv(R)
    H = np.block([[A, -B @ Rinv @ B.T], [-Q, -A.T]])
    w, V = np.linalg.eig(H)
    stable = V[:, w.real < 0]
    assert stable.shape[1] == n, "the Hamiltonian has eigenvalues on the imaginary axis"
    X1, X2 = stable[:n, :], stable[n:, :]
    P = np.real(X2 @ np.linalg.inv(X1))
    P = (P + P.T) / 2
    K = Rinv @ B.T @ P
    return K, P


def gains():
    A, B = upright_linearisation()
    K, P = lqr(A, B, Q, R)
    return A, B, K, P


if __name__ == "__main__":
    A, B, K, P = gains()
    residual = A.T @ P + P @ A - P @ B @ np.linalg.inv(R) @ B.T @ P + Q
    print("A =\n", A)
    print("B =", B.ravel())
    print("K = [K_z, K_z_dot, K_beta, K_beta_dot] =", [f"{k:.10g}" for k in K.ravel()])
    print("Riccati residual:", np.abs(residual).max())
    print("closed-loop poles:", np.linalg.eigvals(A - B @ K))
