"""What a run leaves behind: files (summary.json, trajectory.csv, links and messages), figures, the paper's
figures, the animation (GIF, MP4) and share (run's sharing options: replay page, animation, figure format)."""
