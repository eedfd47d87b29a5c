"""The B-spline path stage: corridor geometry (corridor), control point layout (layout),
headings (headings), the QP (problem) and its back-ends (solvers), the certificate
(certificate), sampling (sampling) and the planning policy with its record (plan, fallback)."""
