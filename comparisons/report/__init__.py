"""The paper reproduction report: its sections (data, figures, text), paper data and summary."""
