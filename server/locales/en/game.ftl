# The game's words (client-wasm): /play gives them to the game as
# `data-strings`, with `{ $name }` written `{name}`. Every id starts with
# `game-`. No message depends on a number's plural (the page gets plain
# text). Objects and places come as whole phrases with their article,
# by grammatical case (`-acc`: the object of a verb), so that languages
# that decline nouns read right; in English the cases are alike.

## The page around the kitchen

game-start = Start
game-ready = Sophie is Ready!
game-canvas-label = Sophie's kitchen (described below)
game-to-survey = Continue to the questionnaire
game-keys = Keys: up or down arrow for feedback (with Shift: full strength).
game-keys-guidance = Keys: up or down arrow for feedback (with Shift: full strength), left or right arrow to highlight an object, Enter to guide Sophie to it.
game-keys-object = Keys: up or down arrow for feedback (with Shift: full strength), left or right arrow to highlight the object it is about, Escape for none.
game-score-goal = Score: { $points } (Sophie baked the cake in { $steps } steps)
game-score-other = Score: { $points } (Sophie did not bake the cake)
game-notice-unreachable = We cannot reach the study server at the moment. The game keeps trying; please check your connection.
game-notice-saving = Saving is delayed, but nothing is lost: the game keeps trying. Please keep this page open.
game-problem = The game cannot go on ({ $why }). Please reload the page; if this keeps happening, tell the researchers.
game-missing = Sorry, the game is missing from this study's server, so it cannot start. Please tell the researchers running the study; reloading will not help.
game-failed = Sorry, the game could not start in this browser. Please reload the page, or try a current version of Firefox, Chrome, Edge or Safari.
game-unsupported = Sorry, this browser cannot run the game (it needs WebAssembly and a canvas). Please try a current version of Firefox, Chrome, Edge or Safari.

## The status bar on the canvas

game-loading = Loading
game-loading-footer = Getting the kitchen ready...
game-practice = Practice
game-practice-not-learning = Sophie is not learning yet
game-practice-hint = Try it: drag up or down on the kitchen to give feedback. Then press Start.
game-practice-hint-mouse = Try it: drag up or down to give feedback, right-click an object to guide. Then press Start.
game-practice-hint-touch = Try it: drag up or down to give feedback, hold a finger on an object to guide. Then press Start.
game-training-status = Trial { $trial } · actions: { $actions }
game-training-learning = Sophie is learning
game-training-acts = Sophie { $action }
game-training-goal = The cake is baked! A new round begins.
game-training-disaster = Oh no! A new round begins.
game-training-gaze = Sophie looks at { $object }
game-training-deciding = Sophie is deciding what to do next
game-training-deciding-guidance = Sophie is deciding what to do next (you may guide her)
game-test-status = Test · step { $step }
game-test-title = Sophie's test
game-test-acts = Test: Sophie { $action }
game-test-alone = Test: Sophie bakes on her own now
game-over = Test over
game-over-score = Score: { $points }
game-over-goal = Sophie baked the cake in { $steps } steps.
game-over-disaster = Sophie's test ended in a disaster.
game-over-truncated = Sophie did not finish within the step limit.
game-over-footer = { $how } Your score: { $points }.
game-broken = Sorry
game-broken-footer = Something went wrong. Please reload the page.

## In the picture

game-label-shelf = Shelf
game-label-table = Table
game-label-oven = Oven
game-label-sophie = Sophie
game-label-flour-bag = FLOUR
game-flash-goal = Goal!
game-flash-disaster = Disaster
game-feedback-about = { $value } about { $object }
game-feedback-practice = practice
game-feedback-sent = sent

## The scene in words (the text alternative below the picture)

game-describe-loading = Loading the kitchen.
game-describe-practice = Practice, Sophie is not learning yet.
game-describe-trial = Trial { $trial }.
game-describe-test = Test.
game-describe-over = The test is over.
game-describe-goal = Goal! The cake is baked.
game-describe-disaster = Disaster!
game-describe-gaze = Sophie looks at { $object }.
game-describe-highlighted = Highlighted: { $object }.
game-describe-holds = Sophie faces { $place } and holds { $object }.
game-describe-empty-handed = Sophie faces { $place } with empty hands.
game-describe-on-shelf = On the shelf: { $objects }.
game-describe-on-table = On the table: { $objects }.
game-describe-in-oven = In the oven: { $objects }.
game-describe-nothing = nothing
# An object with what it holds: the tray or the bowl.
game-describe-with-contents = { $object } { $contents }

## Sophie's actions, after her name

game-action-left = walks left
game-action-right = walks right
game-action-pick-up = picks up { $object }
game-action-put-down = puts down { $object }
game-action-use = uses { $object } on { $target }

## The objects and places, with their article

game-object-flour = the flour
game-object-flour-acc = the flour
game-object-eggs = the eggs
game-object-eggs-acc = the eggs
game-object-spoon = the spoon
game-object-spoon-acc = the spoon
game-object-bowl = the bowl
game-object-bowl-acc = the bowl
game-object-tray = the tray
game-object-tray-acc = the tray
# "Sophie faces ...".
game-place-shelf = the shelf
game-place-table = the table
game-place-oven = the oven

## What the tray and the bowl hold

game-contents-empty = (empty)
game-contents-flour = (with flour)
game-contents-eggs = (with eggs)
game-contents-batter = (with batter)
game-contents-baked = (with a baked cake)
game-contents-both = (with flour and eggs)
game-contents-mixed = (with mixed batter)
