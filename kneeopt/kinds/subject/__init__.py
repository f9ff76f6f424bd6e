"""'subject': one person's knee built from her bones, cartilage and ligaments (docs/subject.md)."""
