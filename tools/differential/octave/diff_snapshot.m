function diff_snapshot (up, first)
  % The state of the step Episode is in, read from Episode's workspace (``up`` frames above the
  % caller of diff_record). first: the episode's start (before the first decision).
  % Row: [episode step a a_y a_rot r1 r2 r3 rho_obs gamma_obs phi_obs s rho gamma phi
  %       vx vy vtheta x y theta ball_x ball_y ball_speed ball_dir f]
  global DIFF
  if (first)
    expr = "diff_pack(0, nan(1,3), nan(1,3), x(5), x(7), x(8), s, x(5), x(7), x(8), Vr(i,:), Pr(i,:), Pb(i,:), Vb(i), dirb(i), 0)";
  else
    expr = "diff_pack(i-1, [a a_y a_rot], r, x_obs(5), x_obs(7), x_obs(8), sp, x(5), x(7), x(8), Vr(i,:), Pr(i,:), Pb(i,:), Vb(i), dirb(i), f)";
  end
  v = diff_up (up + 4, expr);
  DIFF.nsnap += 1;
  if (DIFF.nsnap > rows (DIFF.snap))
    DIFF.snap = [DIFF.snap; zeros(rows (DIFF.snap), columns (DIFF.snap))];
  end
  DIFF.snap(DIFF.nsnap, :) = [DIFF.ep + 1, v];
end
