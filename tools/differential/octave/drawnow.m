function drawnow (varargin)
  % Stand-in for drawnow: Dribbling2d calls it once at the end of each episode's plots, so it is
  % where an episode's statistics (and at some episodes its Q tables) are read from Dribbling2d's
  % workspace. After the last episode asked for, it stops the run.
  global DIFF
  DIFF.ep += 1;
  e = DIFF.ep;
  st = evalin ("caller", "diff_pack(steps, total_reward, faults, Vavg_k, e_time(i,1), tp_faults(i,1), reward(i,:))");
  DIFF.stats(e, :) = st;
  if (any (DIFF.save_eps == e))
    DIFF.Q{end+1} = {e, evalin("caller", "RL.Q"), evalin("caller", "RL.Q_y"), evalin("caller", "RL.Q_rot")};
  end
  if (e >= DIFF.stop)
    error ("differential:stop", "stopped after episode %d", e);
  end
end
