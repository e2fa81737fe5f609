# The game page (/play): each condition's instructions, said for the
# participant's device (a finger where the main pointer is coarse, else a
# mouse) and always for the keyboard (docs/devices.md). The game's own
# words are in game.ftl.

play-title = Teach Sophie to bake a cake
play-game-heading = The game
play-game-robot = Sophie is a small robot in a kitchen with a shelf, a table and an oven. She wants to bake a cake but does not know how: she learns by trying things and from the feedback you give her. At first she will make many mistakes; that is expected.
play-game-cake = A cake needs the ingredients mixed on the tray, and the tray put into the oven. Putting anything else into the oven, or an unfinished tray, is a disaster: the kitchen is reset and Sophie starts again.
play-game-start = Press “Start” to begin. When you think Sophie has learned the task, press “Sophie is Ready!”: she then tries on her own, without your help, which takes at most about 20 seconds to watch. Your score is higher the fewer steps she needs and the shorter the training was.
play-feedback-heading = Feedback
play-feedback-mouse = After each of Sophie's actions you can tell her what you think of it: click in the kitchen and drag up for a reward (green, good) or down for a punishment (red, bad). The further you drag, the stronger the feedback. Sophie learns from your feedback on her last action.
play-feedback-touch = After each of Sophie's actions you can tell her what you think of it: put a finger on the kitchen and drag up for a reward (green, good) or down for a punishment (red, bad). The further you drag, the stronger the feedback. Sophie learns from your feedback on her last action.
play-feedback-keyboard = With a keyboard: select the kitchen with the Tab key, then press the up arrow (or +) for a reward and the down arrow (or -) for a punishment; hold Shift for the strongest.
play-guidance-heading = Guidance
play-guidance-mouse = You can also guide Sophie's attention before she acts: right-click (or Alt-click) an object to suggest that her next action should involve it. Sophie only notices the suggestion if the object is where she is, or in her hands.
play-guidance-touch = You can also guide Sophie's attention before she acts: hold a finger still on an object for half a second to suggest that her next action should involve it. Sophie only notices the suggestion if the object is where she is, or in her hands.
play-guidance-keyboard = With a keyboard: in the kitchen, the left and right arrows highlight one object after another, and Enter guides Sophie to the highlighted one.
play-gaze = Before she acts, Sophie looks at the objects she is thinking of using, one after the other. Watching her gaze tells you what she is considering.
play-object-heading = Feedback about an object
play-object = You can aim your feedback at an object: start dragging on the object. Sophie then knows which object your feedback is about.
play-object-keyboard = With a keyboard, highlight the object with the left and right arrows first (Escape highlights none).
play-back-to = Go back to { $platform }
